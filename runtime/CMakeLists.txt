# The runtime, one static library per concern. Each link line names the layers below it, so a
# layer that reaches upwards (the decoder including the Session, say) fails to link:
#   model     the mapped .taihri file, its config, the tensor table, weight views, Linear
#   image     the RGB image, Pillow-exact resampling, Qwen3-VL preprocessing
#   qwen3vl   the vision encoder, the text decoder, RoPE
#   decode    greedy and grammar-constrained decoding, the TAIHRI grammar
#   taihri    Session (include/taihri/session.h), focal unification, answer parsing, geometry,
#             robot frame, result JSON: what a robot links
#   eval      offline scoring and mesh alignment (not needed on the robot)
#   fixture   the golden-fixture checker and the .npy reader (developer tools and tests)
add_subdirectory(model)
add_subdirectory(image)
add_subdirectory(qwen3vl)
add_subdirectory(decode)
add_subdirectory(taihri)
add_subdirectory(eval)
add_subdirectory(fixture)
