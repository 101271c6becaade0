# The C and C++ examples of jointppo. By default (JOINTPPO_FROM=checkout) they are built against
# the committed headers (include/: jointppo.h, which includes the play-only jointppo_policy.h)
# and the libraries cargo builds (`cargo build --release -p
# libjointppo -p libjointppo_policy -p jointppo-cli`): target/release/libjointppo.so and
# libjointppo.a, the play-only libjointppo_policy.so and .a, and the `jointppo` binary (to export
# the committed model's policy file). Run by scripts/test:
#   cmake -S c-examples -B target/c-examples && cmake --build target/c-examples
#   ctest --test-dir target/c-examples --output-on-failure
# Against an installed SDK (scripts/package's tarball unpacked into PREFIX; scripts/test-sdk):
#   cmake -S c-examples -B build -DJOINTPPO_FROM=package -DCMAKE_PREFIX_PATH=PREFIX   (find_package)
#   PKG_CONFIG_PATH=PREFIX/lib/pkgconfig cmake -S c-examples -B build -DJOINTPPO_FROM=pkg-config
# The `memcheck` tests run the examples (train_c_env and cpp_demo in their --quick mode) under
# Valgrind: any invalid access or definite, indirect or possible leak fails them. policy_demo
# includes only jointppo_policy.h and links only the play-only library (shared, static);
# policy_header_exports checks that header against that library's exports.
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

set(JOINTPPO_FROM checkout CACHE STRING "where jointppo comes from: checkout, package (find_package) or pkg-config")
set_property(CACHE JOINTPPO_FROM PROPERTY STRINGS checkout package pkg-config)

if(JOINTPPO_FROM STREQUAL "checkout")
  get_filename_component(JOINTPPO_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/.." ABSOLUTE)
  set(JOINTPPO_LIB_DIR "${JOINTPPO_ROOT}/target/release" CACHE PATH "where cargo put libjointppo")
  set(LIBTORCH_LIB_DIR "${JOINTPPO_ROOT}/.deps/libtorch/lib" CACHE PATH "libtorch's libraries")

  # The targets of the SDK's CMake package (scripts/package.d/jointppoConfig.cmake.in), by the
  # same names, over the checkout. The shared library finds libtorch through its own rpath; the
  # programs find it by theirs.
  add_library(jointppo::jointppo SHARED IMPORTED)
  set_target_properties(jointppo::jointppo PROPERTIES
    IMPORTED_LOCATION "${JOINTPPO_LIB_DIR}/libjointppo.so"
    INTERFACE_INCLUDE_DIRECTORIES "${JOINTPPO_ROOT}/include")

  # The static library bundles the Rust code; libtorch, the C++ runtime and the system libraries
  # come on the link line.
  add_library(jointppo::jointppo_static STATIC IMPORTED)
  set_target_properties(jointppo::jointppo_static PROPERTIES
    IMPORTED_LOCATION "${JOINTPPO_LIB_DIR}/libjointppo.a"
    INTERFACE_INCLUDE_DIRECTORIES "${JOINTPPO_ROOT}/include"
    INTERFACE_LINK_DIRECTORIES "${LIBTORCH_LIB_DIR}"
    INTERFACE_LINK_LIBRARIES "torch_cpu;c10;stdc++;pthread;dl;m")

  # The play-only library: no libtorch, shared or static.
  add_library(jointppo::policy SHARED IMPORTED)
  set_target_properties(jointppo::policy PROPERTIES
    IMPORTED_LOCATION "${JOINTPPO_LIB_DIR}/libjointppo_policy.so"
    INTERFACE_INCLUDE_DIRECTORIES "${JOINTPPO_ROOT}/include")
  add_library(jointppo::policy_static STATIC IMPORTED)
  set_target_properties(jointppo::policy_static PROPERTIES
    IMPORTED_LOCATION "${JOINTPPO_LIB_DIR}/libjointppo_policy.a"
    INTERFACE_INCLUDE_DIRECTORIES "${JOINTPPO_ROOT}/include"
    INTERFACE_LINK_LIBRARIES "pthread;dl;m")

  set(CMAKE_BUILD_RPATH "${JOINTPPO_LIB_DIR};${LIBTORCH_LIB_DIR}")
elseif(JOINTPPO_FROM STREQUAL "package")
  # The SDK's CMake package (lib/cmake/jointppo); CMake puts its lib/ in the build rpath.
  find_package(jointppo 0.1 CONFIG REQUIRED)
  message(STATUS "jointppo ${jointppo_VERSION} from ${jointppo_DIR}")
elseif(JOINTPPO_FROM STREQUAL "pkg-config")
  # The SDK's pkg-config files (lib/pkgconfig; PKG_CONFIG_PATH): their flags, as they are.
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(JP REQUIRED jointppo)
  pkg_check_modules(JPS REQUIRED jointppo-static)
  pkg_check_modules(JPP REQUIRED jointppo-policy)
  message(STATUS "jointppo ${JP_VERSION} by pkg-config: ${JP_LDFLAGS}")
  add_library(jp_pc_shared INTERFACE)
  target_include_directories(jp_pc_shared INTERFACE ${JP_INCLUDE_DIRS})
  target_link_libraries(jp_pc_shared INTERFACE ${JP_LDFLAGS})
  add_library(jp_pc_static INTERFACE)
  target_include_directories(jp_pc_static INTERFACE ${JPS_INCLUDE_DIRS})
  target_link_libraries(jp_pc_static INTERFACE ${JPS_LDFLAGS})
  add_library(jp_pc_policy INTERFACE)
  target_include_directories(jp_pc_policy INTERFACE ${JPP_INCLUDE_DIRS})
  target_link_libraries(jp_pc_policy INTERFACE ${JPP_LDFLAGS})
  set(JP_SHARED jp_pc_shared)
  set(JP_STATIC jp_pc_static)
  set(JP_POLICY_SHARED jp_pc_policy)
else()
  message(FATAL_ERROR "JOINTPPO_FROM is '${JOINTPPO_FROM}': checkout, package or pkg-config")
endif()
if(NOT JOINTPPO_FROM STREQUAL "pkg-config")
  set(JP_SHARED jointppo::jointppo)
  set(JP_STATIC jointppo::jointppo_static)
  set(JP_POLICY_SHARED jointppo::policy)
  set(JP_POLICY_STATIC jointppo::policy_static)
endif()

add_executable(loss_demo loss_demo.c)
target_link_libraries(loss_demo PRIVATE ${JP_SHARED} m)
add_executable(loss_demo_static loss_demo.c)
target_link_libraries(loss_demo_static PRIVATE ${JP_STATIC})
add_executable(train_c_env train_c_env.c)
target_link_libraries(train_c_env PRIVATE ${JP_SHARED} m)
add_executable(cpp_demo cpp_demo.cpp)
target_link_libraries(cpp_demo PRIVATE ${JP_SHARED})
# The same program over the play-only library (shared, static) and over the full one.
get_filename_component(JOINTPPO_CHECKOUT "${CMAKE_CURRENT_SOURCE_DIR}/.." ABSOLUTE)
set(MODEL "${JOINTPPO_CHECKOUT}/models/microrts-10x10-coacai.safetensors")
set(EXPORTED "${CMAKE_CURRENT_BINARY_DIR}/microrts.policy.safetensors")
add_executable(policy_demo policy_demo.c)
target_link_libraries(policy_demo PRIVATE ${JP_POLICY_SHARED} m)
add_executable(policy_demo_full policy_demo.c)
target_link_libraries(policy_demo_full PRIVATE ${JP_SHARED} m)
if(JP_POLICY_STATIC)
  add_executable(policy_demo_static policy_demo.c)
  target_link_libraries(policy_demo_static PRIVATE ${JP_POLICY_STATIC} m)
endif()

enable_testing()
add_test(NAME loss_demo COMMAND loss_demo)
add_test(NAME loss_demo_static COMMAND loss_demo_static)
add_test(NAME train_c_env COMMAND train_c_env train_c_env.safetensors)
add_test(NAME cpp_demo COMMAND cpp_demo)
if(JOINTPPO_FROM STREQUAL "checkout")
  # The checkout's CLI writes the committed model's policy file; the demos read both.
  add_test(NAME export_model
           COMMAND ${JOINTPPO_CHECKOUT}/target/release/jointppo export --checkpoint ${MODEL} --out ${EXPORTED})
  set_tests_properties(export_model PROPERTIES FIXTURES_SETUP exported_model)
  set(POLICY_ARGS ${MODEL} ${EXPORTED} "${JOINTPPO_CHECKOUT}/models/microrts-gridnet-10x10.safetensors")
else()
  set(POLICY_ARGS ${MODEL})
endif()
add_test(NAME policy_demo COMMAND policy_demo ${POLICY_ARGS})
add_test(NAME policy_demo_full COMMAND policy_demo_full ${POLICY_ARGS})
set_tests_properties(policy_demo policy_demo_full PROPERTIES FIXTURES_REQUIRED exported_model)
# policy_demo loads the play-only library and nothing of the full one or of libtorch.
add_test(NAME policy_demo_loads_only_the_play_only_library
         COMMAND sh -c "readelf -d \"$1\" | grep NEEDED | grep -q 'libjointppo_policy\\.so' && ! readelf -d \"$1\" | grep NEEDED | grep -E 'libjointppo\\.so|libtorch|libc10|libstdc'"
                 sh $<TARGET_FILE:policy_demo>)
if(JP_POLICY_STATIC)
  add_test(NAME policy_demo_static COMMAND policy_demo_static ${POLICY_ARGS})
  set_tests_properties(policy_demo_static PROPERTIES FIXTURES_REQUIRED exported_model)
  # The play-only library and its static program need no libtorch (nor the C++ runtime), and
  # the program no libjointppo*.so.
  add_test(NAME policy_lib_needs_no_libtorch
           COMMAND sh -c "readelf -d \"$1\" \"$2\" | grep NEEDED && ! readelf -d \"$1\" \"$2\" | grep NEEDED | grep -E 'libtorch|libc10|libstdc|libjointppo'"
                   sh $<TARGET_FILE:${JP_POLICY_SHARED}> $<TARGET_FILE:policy_demo_static>)
  # jointppo_policy.h declares exactly what libjointppo_policy.so exports, and links alone.
  add_test(NAME policy_header_exports
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/policy_header_exports.sh ${CMAKE_C_COMPILER}
                   $<TARGET_PROPERTY:${JP_POLICY_SHARED},INTERFACE_INCLUDE_DIRECTORIES>
                   $<TARGET_FILE:${JP_POLICY_SHARED}> $<TARGET_FILE:${JP_POLICY_STATIC}>
                   ${CMAKE_CURRENT_BINARY_DIR}/policy_header_exports)
endif()

find_program(VALGRIND valgrind REQUIRED)
set(MEMCHECK ${VALGRIND} --error-exitcode=99 --leak-check=full
    --errors-for-leak-kinds=definite,indirect,possible
    --suppressions=${CMAKE_CURRENT_SOURCE_DIR}/valgrind.supp)
add_test(NAME memcheck_loss_demo COMMAND ${MEMCHECK} $<TARGET_FILE:loss_demo>)
add_test(NAME memcheck_train_c_env
         COMMAND ${MEMCHECK} $<TARGET_FILE:train_c_env> --quick memcheck_train_c_env.safetensors)
add_test(NAME memcheck_cpp_demo COMMAND ${MEMCHECK} $<TARGET_FILE:cpp_demo> --quick)
set_tests_properties(memcheck_loss_demo memcheck_train_c_env memcheck_cpp_demo
                     PROPERTIES LABELS memcheck TIMEOUT 600)
add_test(NAME memcheck_policy_demo COMMAND ${MEMCHECK} $<TARGET_FILE:policy_demo> ${POLICY_ARGS})
set_tests_properties(memcheck_policy_demo PROPERTIES FIXTURES_REQUIRED exported_model
                     LABELS memcheck TIMEOUT 600)
