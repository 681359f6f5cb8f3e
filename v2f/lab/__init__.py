"""The virtual compression lab: priors, plate-compression tests, point detection and the dataset."""
