"""Scores of a registered reconstruction against its ground truth: seven metrics, each named, directed and versioned."""

from scout.metrics.contract import Metric, ScoringPair, UnusableMeshError, failure_score
from scout.metrics.registry import get_metric, list_metrics, register_metric, score_pair

__all__ = ["Metric", "ScoringPair", "UnusableMeshError", "failure_score", "get_metric", "list_metrics",
           "register_metric", "score_pair"]
