# A C++ program built against an installed posefree (cmake --install BUILD --prefix P):
#   cmake -S examples/score_poses -B /tmp/score_poses -DCMAKE_PREFIX_PATH=P
#   cmake --build /tmp/score_poses && /tmp/score_poses/score_poses
cmake_minimum_required(VERSION 3.25)
project(score_poses LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(posefree 0.1 REQUIRED COMPONENTS engine)
add_executable(score_poses score_poses.cpp)
target_link_libraries(score_poses PRIVATE posefree::engine)
# The mesh it scores by default: the toy figure the package ships.
target_compile_definitions(score_poses PRIVATE DEFAULT_MESH="${posefree_ASSETS_DIR}/toy_figure.ply")
