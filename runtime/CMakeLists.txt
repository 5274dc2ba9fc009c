taihri_library(taihri_runtime ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(taihri_runtime PUBLIC taihri_kernels taihri_tokenizer taihri_opencv_imgproc Eigen3::Eigen
                      PRIVATE nlohmann_json::nlohmann_json)
