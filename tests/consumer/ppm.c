#include "ppm.h"

#include <stdio.h>
#include <stdlib.h>

uint8_t* read_ppm(const char* path, int* width, int* height) {
  FILE* f = fopen(path, "rb");
  if (!f) {
    fprintf(stderr, "read_ppm: cannot open %s\n", path);
    return NULL;
  }
  int maxval = 0;
  uint8_t* pixels = NULL;
  if (fscanf(f, "P6 %d %d %d", width, height, &maxval) != 3 || maxval != 255 || *width <= 0 ||
      *height <= 0 || fgetc(f) == EOF) {
    fprintf(stderr, "read_ppm: %s is not a binary 8-bit PPM (P6)\n", path);
  } else {
    size_t size = (size_t)*width * (size_t)*height * 3;
    pixels = malloc(size);
    if (pixels && fread(pixels, 1, size, f) != size) {
      fprintf(stderr, "read_ppm: %s is shorter than its header says\n", path);
      free(pixels);
      pixels = NULL;
    }
  }
  fclose(f);
  return pixels;
}
