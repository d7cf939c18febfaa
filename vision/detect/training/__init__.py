"""Training the detector: Darknet's YOLO loss and a resumable SGD loop (imports inference, never the reverse)."""
