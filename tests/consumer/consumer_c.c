/* consumer_c MODEL FRAME.ppm FX FY CX CY PROMPT: prints taihri_version() on the first line, then
 * the result JSON of one request through the C API. */
#include <stdio.h>
#include <stdlib.h>

#include "ppm.h"
#include "taihri/taihri_c.h"

int main(int argc, char** argv) {
  if (argc != 8) {
    fprintf(stderr, "usage: consumer_c MODEL FRAME.ppm FX FY CX CY PROMPT\n");
    return 2;
  }
  taihri_image image = {0};
  uint8_t* pixels = read_ppm(argv[2], &image.width, &image.height);
  if (!pixels) return 1;
  image.data = pixels;
  image.layout = TAIHRI_IMAGE_RGB8;
  taihri_intrinsics intrinsics = {atof(argv[3]), atof(argv[4]), atof(argv[5]), atof(argv[6])};
  taihri_request request;
  taihri_request_init(&request);
  request.instruction = argv[7];

  printf("%s\n", taihri_version());
  taihri_session* session = NULL;
  taihri_result* result = NULL;
  int status = taihri_session_open(argv[1], 1, &session);
  if (status == TAIHRI_OK) status = taihri_run(session, &image, &intrinsics, &request, &result);
  if (status != TAIHRI_OK) {
    fprintf(stderr, "consumer_c: %s\n", taihri_last_error());
  } else {
    printf("%s\n", taihri_result_json(result));
  }
  taihri_result_free(result);
  taihri_session_close(session);
  free(pixels);
  return status == TAIHRI_OK ? 0 : 1;
}
