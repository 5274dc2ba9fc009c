taihri_library(taihri_session session.cpp input.cpp keypoints.cpp geometry.cpp confidence.cpp robot_frame.cpp
               result_json.cpp json_io.cpp camera_info.cpp smoothing.cpp watchdog.cpp)
target_link_libraries(taihri_session PUBLIC taihri_decode taihri_image taihri_qwen3vl taihri_model
                      taihri_tokenizer PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
