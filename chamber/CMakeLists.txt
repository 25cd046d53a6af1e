# thermocal::chamber — everything about a chamber run: log format and readers, validation,
# segmentation, dT/dt estimation, chamber profiles, the simulator.
file(GLOB CHAMBER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(chamber ${CHAMBER_SOURCES})
add_library(thermocal::chamber ALIAS chamber)
target_include_directories(chamber PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_compile_features(chamber PUBLIC cxx_std_20)
find_package(OpenSSL REQUIRED)  # libcrypto: SHA-256 of input logs (provenance)
target_link_libraries(chamber PUBLIC thermocal::thermal_models nlohmann_json::nlohmann_json
                              PRIVATE fmt::fmt OpenSSL::Crypto)
