"""The YOLOv3-tiny droplet detector.

darknet_cfg.py      Darknet .cfg parser
yolo_model.py       one generic builder: cfg -> PyTorch module
darknet_weights.py  Darknet .weights read and write, bit-exact
decode.py           raw YOLO heads -> boxes; frames -> network input
detector.py         Detector: frames of any size -> boxes (torch, ONNX Runtime, int8)
export.py           ONNX and Darknet export (python -m vision.export)
quantize.py         int8 ONNX model (static QDQ), cached
synthetic.py        synthetic droplet images labelled with the solver's ground-truth rule
appearance.py       the same droplets in a random camera look (polarity, rims, contrast, light, blur, noise, JPEG)
scale.py            the droplets' typical size in any frames; detection on resampled frames
look.py             frames brought to the solver's look before detection (inverted, grey levels stretched)
dataset.py          Darknet-layout datasets: write (python -m vision.dataset) and read
average_precision.py  AP@0.5 as Darknet's ``detector map``
evaluate.py         AP@0.5 of a detector on images, datasets or frames files (python -m vision.evaluate)
training/           the YOLO loss and the training loop (python -m vision.train)
"""
