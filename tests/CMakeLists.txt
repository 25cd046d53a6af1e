include(GoogleTest)

# Test executables whose suite fixture (SetUpTestSuite) runs an expensive pipeline once for all
# their tests: ctest runs each of these as one test (one process), not one process per TEST, so
# the pipeline runs once; gtest still names every failing TEST in the output.
set(THERMOCAL_WHOLE_TESTS golden_test validate_cli_test output_cli_test slurm_test
    prior_fleet_test triad_pipeline_test gyro_g_pipeline_test gyro_rate_fit_test
    gyro_rate_pipeline_test)

# thermocal_add_test(name SOURCES...) — one gtest executable per concept, registered with ctest.
function(thermocal_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE thermocal::pipeline GTest::gtest GTest::gtest_main Ceres::ceres
                        SUNDIALS::cvodes_shared SUNDIALS::nvecserial_shared)
  target_compile_definitions(${name} PRIVATE
    THERMOCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    THERMOCAL_BINARY="$<TARGET_FILE:thermocal>")
  add_dependencies(${name} thermocal)
  if(name IN_LIST THERMOCAL_WHOLE_TESTS)
    add_test(NAME ${name} COMMAND ${name} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(${name} PROPERTIES TIMEOUT 900)
  else()
    gtest_discover_tests(${name} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} DISCOVERY_TIMEOUT 60
                         PROPERTIES TIMEOUT 600)
  endif()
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
