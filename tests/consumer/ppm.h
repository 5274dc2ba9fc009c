/* Reads a binary PPM (P6, maxval 255) into a malloc'ed RGB buffer: enough image input for the
 * consumer programs without an image library. */
#ifndef TAIHRI_CONSUMER_PPM_H
#define TAIHRI_CONSUMER_PPM_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Returns the pixels (free() them) and sets *width, *height; NULL with a message on stderr. */
uint8_t* read_ppm(const char* path, int* width, int* height);

#ifdef __cplusplus
}
#endif

#endif
