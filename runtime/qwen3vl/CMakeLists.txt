taihri_library(taihri_qwen3vl rope.cpp vision.cpp text.cpp)
target_link_libraries(taihri_qwen3vl PUBLIC taihri_model)
