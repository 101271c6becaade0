# The C and C++ examples of jointppo, built against the committed headers (include/) and the
# libraries cargo builds (`cargo build --release -p libjointppo -p libjointppo_policy -p
# jointppo-cli`): target/release/libjointppo.so and libjointppo.a, the play-only
# libjointppo_policy.so and .a, and the `jointppo` binary (to export the committed model's
# policy file). Run by scripts/test:
#   cmake -S c-examples -B target/c-examples && cmake --build target/c-examples
#   ctest --test-dir target/c-examples --output-on-failure
# The `memcheck` tests run the examples (train_c_env and cpp_demo in their --quick mode) under
# Valgrind: any invalid access or definite, indirect or possible leak fails them.
cmake_minimum_required(VERSION 3.16)
project(jointppo_examples LANGUAGES C CXX)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
add_compile_options(-Wall -Wextra -Wpedantic -Werror)

get_filename_component(JOINTPPO_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/.." ABSOLUTE)
set(JOINTPPO_LIB_DIR "${JOINTPPO_ROOT}/target/release" CACHE PATH "where cargo put libjointppo")
set(LIBTORCH_LIB_DIR "${JOINTPPO_ROOT}/.deps/libtorch/lib" CACHE PATH "libtorch's libraries")

# The shared library finds libtorch through its own rpath; the programs find it by theirs.
add_library(jointppo SHARED IMPORTED)
set_target_properties(jointppo PROPERTIES
  IMPORTED_LOCATION "${JOINTPPO_LIB_DIR}/libjointppo.so"
  INTERFACE_INCLUDE_DIRECTORIES "${JOINTPPO_ROOT}/include")

# The static library bundles the Rust code; libtorch, the C++ runtime and the system libraries
# come on the link line.
add_library(jointppo_static STATIC IMPORTED)
set_target_properties(jointppo_static PROPERTIES
  IMPORTED_LOCATION "${JOINTPPO_LIB_DIR}/libjointppo.a"
  INTERFACE_INCLUDE_DIRECTORIES "${JOINTPPO_ROOT}/include"
  INTERFACE_LINK_DIRECTORIES "${LIBTORCH_LIB_DIR}"
  INTERFACE_LINK_LIBRARIES "torch_cpu;c10;stdc++;pthread;dl;m")

# The play-only library: no libtorch, shared or static.
add_library(jointppo_policy SHARED IMPORTED)
set_target_properties(jointppo_policy PROPERTIES
  IMPORTED_LOCATION "${JOINTPPO_LIB_DIR}/libjointppo_policy.so"
  INTERFACE_INCLUDE_DIRECTORIES "${JOINTPPO_ROOT}/include")
add_library(jointppo_policy_static STATIC IMPORTED)
set_target_properties(jointppo_policy_static PROPERTIES
  IMPORTED_LOCATION "${JOINTPPO_LIB_DIR}/libjointppo_policy.a"
  INTERFACE_INCLUDE_DIRECTORIES "${JOINTPPO_ROOT}/include"
  INTERFACE_LINK_LIBRARIES "pthread;dl;m")

set(CMAKE_BUILD_RPATH "${JOINTPPO_LIB_DIR};${LIBTORCH_LIB_DIR}")

add_executable(loss_demo loss_demo.c)
target_link_libraries(loss_demo PRIVATE jointppo m)
add_executable(loss_demo_static loss_demo.c)
target_link_libraries(loss_demo_static PRIVATE jointppo_static)
add_executable(train_c_env train_c_env.c)
target_link_libraries(train_c_env PRIVATE jointppo m)
add_executable(cpp_demo cpp_demo.cpp)
target_link_libraries(cpp_demo PRIVATE jointppo)
# The same program over the play-only library (shared, static) and over the full one.
add_executable(policy_demo policy_demo.c)
target_link_libraries(policy_demo PRIVATE jointppo_policy m)
add_executable(policy_demo_static policy_demo.c)
target_link_libraries(policy_demo_static PRIVATE jointppo_policy_static m)
add_executable(policy_demo_full policy_demo.c)
target_link_libraries(policy_demo_full PRIVATE jointppo m)
set(MODEL "${JOINTPPO_ROOT}/models/microrts-10x10-coacai.safetensors")
set(EXPORTED "${CMAKE_CURRENT_BINARY_DIR}/microrts.policy.safetensors")

enable_testing()
add_test(NAME loss_demo COMMAND loss_demo)
add_test(NAME loss_demo_static COMMAND loss_demo_static)
add_test(NAME train_c_env COMMAND train_c_env train_c_env.safetensors)
add_test(NAME cpp_demo COMMAND cpp_demo)
add_test(NAME export_model
         COMMAND ${JOINTPPO_ROOT}/target/release/jointppo export --checkpoint ${MODEL} --out ${EXPORTED})
set_tests_properties(export_model PROPERTIES FIXTURES_SETUP exported_model)
add_test(NAME policy_demo COMMAND policy_demo ${MODEL} ${EXPORTED})
add_test(NAME policy_demo_static COMMAND policy_demo_static ${MODEL} ${EXPORTED})
add_test(NAME policy_demo_full COMMAND policy_demo_full ${MODEL} ${EXPORTED})
set_tests_properties(policy_demo policy_demo_static policy_demo_full
                     PROPERTIES FIXTURES_REQUIRED exported_model)
# The play-only library and its programs need no libtorch (nor the C++ runtime).
add_test(NAME policy_lib_needs_no_libtorch
         COMMAND sh -c "readelf -d \"$1\" \"$2\" | grep NEEDED && ! readelf -d \"$1\" \"$2\" | grep NEEDED | grep -E 'libtorch|libc10|libstdc'"
                 sh ${JOINTPPO_LIB_DIR}/libjointppo_policy.so $<TARGET_FILE:policy_demo_static>)

find_program(VALGRIND valgrind REQUIRED)
set(MEMCHECK ${VALGRIND} --error-exitcode=99 --leak-check=full
    --errors-for-leak-kinds=definite,indirect,possible
    --suppressions=${CMAKE_CURRENT_SOURCE_DIR}/valgrind.supp)
add_test(NAME memcheck_loss_demo COMMAND ${MEMCHECK} $<TARGET_FILE:loss_demo>)
add_test(NAME memcheck_train_c_env
         COMMAND ${MEMCHECK} $<TARGET_FILE:train_c_env> --quick memcheck_train_c_env.safetensors)
add_test(NAME memcheck_cpp_demo COMMAND ${MEMCHECK} $<TARGET_FILE:cpp_demo> --quick)
add_test(NAME memcheck_policy_demo COMMAND ${MEMCHECK} $<TARGET_FILE:policy_demo> ${MODEL} ${EXPORTED})
set_tests_properties(memcheck_policy_demo PROPERTIES FIXTURES_REQUIRED exported_model)
set_tests_properties(memcheck_loss_demo memcheck_train_c_env memcheck_cpp_demo memcheck_policy_demo
                     PROPERTIES LABELS memcheck TIMEOUT 600)
