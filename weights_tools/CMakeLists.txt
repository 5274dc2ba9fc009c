# Writing model files (Hugging Face conversion, random models); nothing at run time links it.
taihri_library(taihri_weights_tools convert.cpp hf_config.cpp make_random.cpp model_writer.cpp presets.cpp
               safetensors.cpp storage_policy.cpp)
target_link_libraries(taihri_weights_tools PUBLIC taihri_model taihri_tokenizer PRIVATE nlohmann_json::nlohmann_json)
