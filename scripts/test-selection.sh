# Which tests each suite run takes; sourced by scripts/test.sh, sanitize.sh, test-arm.sh and
# test-x86-isas.sh, and by .ci/run.
#
# The serve soak (5,000 requests, tests/serve/serve_soak_test.cpp) runs once, natively, as a
# .ci/run step of its own: a ctest -E/-R regex.
TAIHRI_SOAK_TESTS='ServeSoak\.'
# Test areas (ctest labels) that never call a dispatched kernel, or reach the kernels only through
# the Session the session and demo areas test directly (serve, cli: the command line's handling
# of inputs and outputs): the forced x86 runs leave them out, since their answers cannot differ
# between paths.
TAIHRI_KERNEL_FREE_AREAS='^(tokenizer|preprocess|model_file|convert|grammar|taihri|serve|cli)$'
# What the emulated ARM cores below the first run (qemu costs 10-50x): every dispatched kernel
# against its generic twin, the quantized formats, the f32 and quantized forward passes against
# their references, and the demo model's answers in f32, q8 and q4.
TAIHRI_KERNEL_PATH_AREAS='^(kernels|quant|forward|demo)$'
