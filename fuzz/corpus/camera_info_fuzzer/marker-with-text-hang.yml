%YAML:1.0
---%YAML:1.0
----
image_widt: 640
ima
image_height: 480
camera_matrixge_w