"""learning/features.py: the kernel's features and windows under learning's names."""

from learning import features
from sim import contact_state


def test_the_features_and_windows_are_the_kernels():
    for name in features.__all__:
        assert getattr(features, name) is getattr(contact_state, name)
