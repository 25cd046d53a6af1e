include(GoogleTest)

# thermocal_add_test(name SOURCES...) — one gtest executable per concept, registered with ctest.
function(thermocal_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE thermocal::pipeline GTest::gtest GTest::gtest_main Ceres::ceres
                        SUNDIALS::cvodes_shared SUNDIALS::nvecserial_shared)
  target_compile_definitions(${name} PRIVATE
    THERMOCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    THERMOCAL_BINARY="$<TARGET_FILE:thermocal>")
  add_dependencies(${name} thermocal)
  gtest_discover_tests(${name} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} DISCOVERY_TIMEOUT 60
                       PROPERTIES TIMEOUT 600)
endfunction()

file(GLOB TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(src ${TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  thermocal_add_test(${name} ${src})
endforeach()

if(THERMOCAL_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*_bench.cc)
  foreach(src ${BENCH_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE thermocal::pipeline benchmark::benchmark benchmark::benchmark_main)
    target_compile_definitions(${name} PRIVATE
      THERMOCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
      THERMOCAL_BINARY="$<TARGET_FILE:thermocal>")
  endforeach()
endif()
