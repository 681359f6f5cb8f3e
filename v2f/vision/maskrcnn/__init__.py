"""Mask R-CNN (torchvision) for dates: the network (`model.py`), its training on the twin's renders and their
ground-truth masks (`training.py`), and a `Segmenter` for the pipeline from a checkpoint (`segmenter.py`).

ResNet-50 FPN as in the paper's Table II; ResNet-18 FPN is the lighter CPU option. Weights start random unless the
user gives a local file (COCO weights, say): nothing is downloaded. The paper's optimiser: SGD, lr 0.001,
momentum 0.9, weight decay 5e-4, batch 2, mask-loss weight 1.5, early stopping after 5 epochs without improvement.
"""
