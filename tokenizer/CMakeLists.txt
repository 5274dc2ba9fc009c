taihri_library(taihri_tokenizer ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(taihri_tokenizer PRIVATE nlohmann_json::nlohmann_json)
