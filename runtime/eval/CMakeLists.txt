taihri_library(taihri_eval evaluation.cpp mesh_align.cpp)
target_link_libraries(taihri_eval PUBLIC taihri_session PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>
                      $<BUILD_INTERFACE:Eigen3::Eigen>)
