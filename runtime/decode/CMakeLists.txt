taihri_library(taihri_decode sampling.cpp generate.cpp constrained.cpp bin_distribution.cpp grammar_compile.cpp grammar_state.cpp)
target_link_libraries(taihri_decode PUBLIC taihri_qwen3vl taihri_tokenizer)
