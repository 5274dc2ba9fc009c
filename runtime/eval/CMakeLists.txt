taihri_library(taihri_eval evaluation.cpp mesh_align.cpp)
target_link_libraries(taihri_eval PUBLIC taihri_session PRIVATE nlohmann_json::nlohmann_json Eigen3::Eigen)
