%YAML:1.0
   --v-ÿÿÿÿÿÿÿmatrix
 0
image_height: 480
camera_matrix: !!opencv-matrix
   r., 00., 1. ]
disefficients: !!opencv-ÿÿÿÿÿÿÿmatrix
   rows: 1
   col   data: [ 0.06, 0., 0., 0., 0. ]
