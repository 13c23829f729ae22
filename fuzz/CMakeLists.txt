# Fuzzing the NIfTI reader. See fuzz/README.md.
#
# fuzz_nifti_replay (every compiler): the fuzz entry point with a plain main()
# that replays files; CTest runs it over the regression corpus.
# fuzz_nifti (clang only): the libFuzzer binary, with the formats sources
# compiled into it under the same -fsanitize=fuzzer,address,undefined flags.

add_executable(fuzz_nifti_replay fuzz_nifti.cpp standalone_main.cpp)
target_link_libraries(fuzz_nifti_replay PRIVATE boldcast_formats)
if(TARGET boldcast_web_node)
  target_link_libraries(fuzz_nifti_replay PRIVATE boldcast_web_node)  # a node program under emscripten
endif()
boldcast_warnings(fuzz_nifti_replay)

if(BOLDCAST_TESTS)
  enable_testing()
  add_test(NAME fuzz/nifti_corpus_replay
           COMMAND fuzz_nifti_replay ${CMAKE_CURRENT_SOURCE_DIR}/corpus/nifti)
  set_tests_properties(fuzz/nifti_corpus_replay PROPERTIES TIMEOUT 300)
endif()

# Not under emscripten: wasm has no libFuzzer.
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang" AND NOT EMSCRIPTEN)
  set(BOLDCAST_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
                          -fno-omit-frame-pointer -g)
  # The formats library's own source list, so the fuzz binary never drifts from it.
  get_target_property(boldcast_fuzz_formats_sources boldcast_formats SOURCES)
  list(TRANSFORM boldcast_fuzz_formats_sources PREPEND ${PROJECT_SOURCE_DIR}/formats/)
  add_executable(fuzz_nifti fuzz_nifti.cpp ${boldcast_fuzz_formats_sources})
  target_include_directories(fuzz_nifti PRIVATE
    ${CMAKE_CURRENT_SOURCE_DIR}/../formats/include ${CMAKE_CURRENT_SOURCE_DIR}/../formats/src)
  target_link_libraries(fuzz_nifti PRIVATE ZLIB::ZLIB Threads::Threads PkgConfig::LZ4 PkgConfig::ZSTD nlohmann_json::nlohmann_json)
  target_compile_options(fuzz_nifti PRIVATE ${BOLDCAST_FUZZ_FLAGS})
  target_link_options(fuzz_nifti PRIVATE ${BOLDCAST_FUZZ_FLAGS})
  boldcast_warnings(fuzz_nifti)
endif()
