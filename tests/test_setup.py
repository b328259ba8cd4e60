"""The setup installs what the suite needs and nothing heavier."""

from __future__ import annotations

import torch


def test_open3d_imports_with_its_system_library():
    import open3d

    assert open3d.__version__ == "0.20.0"


def test_torch_is_the_cpu_build_within_the_pinned_range():
    major, minor, *_ = (int(part) for part in torch.__version__.split("+")[0].split("."))
    assert (major, minor) <= (2, 13)
    assert torch.version.cuda is None
