"""The causal DREAM-PCD pipeline: NCA + SAA + RDM + temporal fusion, with ablation switches.

    from dreampcd.datasets import Sequence
    from dreampcd.pipeline import DreamPCD, PipelineConfig

    for frame in DreamPCD(PipelineConfig()).run(Sequence("my_sequence")):
        frame.output  # world-frame reconstruction using data up to this frame
"""

from dreampcd.pipeline.config import PipelineConfig
from dreampcd.pipeline.core import DreamPCD, PipelineFrame, PipelineRun
from dreampcd.pipeline.outliers import statistical_outlier_mask
from dreampcd.pipeline.reconstruct import (
    ReconstructSummary,
    labelled_network_inputs,
    reconstruct_sequence,
    write_network_inputs,
)

__all__ = [
    "DreamPCD",
    "PipelineConfig",
    "PipelineFrame",
    "PipelineRun",
    "ReconstructSummary",
    "labelled_network_inputs",
    "reconstruct_sequence",
    "statistical_outlier_mask",
    "write_network_inputs",
]
