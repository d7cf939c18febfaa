"""vision: droplets found and followed in images; knows nothing of the solver (it sees frames and boxes).

    conventions.py  frames (grey uint8, padding) and boxes (x, y, w, h px, pixel centres at integers),
                    IoU, NMS, YOLO label rows: the one place each convention lives (numpy only)
    detect/         YOLOv3-tiny: Darknet cfg and weights, the network, inference (torch, ONNX Runtime,
                    int8), export, AP@0.5, synthetic images; detect/training/ trains it
    track/          DeepSORT (Kalman filter, cascade and IoU matching), MOTChallenge files, centroids
                    measured in the image
    embed/          the appearance embedder DeepSORT can use, its synthetic crops and its training
    models/         the shipped model files (package data)

Imports point downward only: training imports inference, never the reverse;
``conventions`` imports no torch.
"""
