# libFuzzer targets for the decoders that take bytes from outside: polar PNG and Colossus stream.
# Configure with clang++ and -DDRTR_BUILD_FUZZERS=ON; scripts/run-fuzzers.sh does it all.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "DRTR_BUILD_FUZZERS needs clang++ (libFuzzer); got ${CMAKE_CXX_COMPILER_ID}")
endif()

foreach(name fuzz_polar_png fuzz_colossus)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE drtr::drtr)
  target_compile_definitions(${name} PRIVATE FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION)
  target_compile_options(${name} PRIVATE -g -O1 -fsanitize=fuzzer,address,undefined
                         -fno-sanitize-recover=all)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()

# Writes small seed inputs: partial polar PNG scans and encoded RAS3/RAS6 Colossus streams.
add_executable(make_fuzz_seeds make_fuzz_seeds.cpp)
target_link_libraries(make_fuzz_seeds PRIVATE drtr::drtr)
