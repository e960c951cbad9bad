# Not a build file: a stand-in for the top-level CMakeLists.txt where cider_tools was renamed, so
# check_layers.py's map of layers to targets no longer matches and it must refuse to pass.
#   cider::core       detail/ core/ autodiff/ nn/ optim/ routing/ losses/
#   cider::rl         data/ env/ eval/ algo/
#   cider::baselines  baselines/
add_library(cider_core INTERFACE)
target_link_libraries(cider_core INTERFACE Eigen3::Eigen nlohmann_json::nlohmann_json)
add_library(cider_rl INTERFACE)
target_link_libraries(cider_rl INTERFACE cider_core)
add_library(cider_baselines INTERFACE)
target_link_libraries(cider_baselines INTERFACE cider_rl)
add_library(cider_utils INTERFACE)
target_link_libraries(cider_utils INTERFACE cider_rl)
add_library(cider INTERFACE)
target_link_libraries(cider INTERFACE cider_baselines cider_utils)
add_library(cider_fleet INTERFACE)
target_link_libraries(cider_fleet INTERFACE cider cppzmq)
