"""Eigenposes: normalised PCA of joint angles, periodic cycles, the cylindrical action subspace and
its scaling (thesis Ch. 3, §6.2, App. A), and NLPCA/CNLPCA segmentation (Ch. 2)."""

from eigenpose.cycle import Cycle, extract_cycle
from eigenpose.cylindrical import CylindricalFrame
from eigenpose.embedding import PeriodicRBF, PeriodicSpline
from eigenpose.model import EigenposeModel
from eigenpose.nlpca import CNLPCA, NLPCA
from eigenpose.segmentation import Segmentation, SegmentationParameters, segment
from eigenpose.subspace import ActionSubspace

__all__ = ["CNLPCA", "NLPCA", "ActionSubspace", "Cycle", "CylindricalFrame", "EigenposeModel",
           "PeriodicRBF", "PeriodicSpline", "Segmentation", "SegmentationParameters",
           "extract_cycle", "segment"]
