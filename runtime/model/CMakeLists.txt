taihri_library(taihri_model model_file.cpp model_config.cpp tensor_table.cpp weights.cpp linear.cpp)
target_link_libraries(taihri_model PUBLIC taihri_kernels)
