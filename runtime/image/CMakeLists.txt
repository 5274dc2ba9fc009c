taihri_library(taihri_image image.cpp resample.cpp preprocess.cpp)
target_link_libraries(taihri_image PUBLIC taihri_model $<BUILD_INTERFACE:taihri_opencv_core>
                      $<INSTALL_INTERFACE:taihri::opencv_core>)
