"""The droplet appearance embedder DeepSORT can use.

crops.py     synthetic droplet crops with identity labels (training data)
embedder.py  EmbedderNet and Embedder: crops around boxes -> 128-d unit features
train.py     batch-hard triplet training (python -m vision.train_embedder)
"""
