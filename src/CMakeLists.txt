# The thermocal command line: thin wrappers around the pipeline steps.
file(GLOB PIPELINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(FILTER PIPELINE_SOURCES EXCLUDE REGEX ".*/main\\.cc$")
add_library(thermocal_pipeline ${PIPELINE_SOURCES})
add_library(thermocal::pipeline ALIAS thermocal_pipeline)
target_include_directories(thermocal_pipeline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
                                                     ${PROJECT_BINARY_DIR}/generated)
target_link_libraries(thermocal_pipeline PUBLIC thermocal::chamber thermocal::thermal_models
                      nlohmann_json::nlohmann_json fmt::fmt CLI11::CLI11)
add_executable(thermocal main.cc)
target_link_libraries(thermocal PRIVATE thermocal::pipeline)
