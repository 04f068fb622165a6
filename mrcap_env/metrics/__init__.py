"""The metrics of an episode: one table of what each means (`spec`), the summary (`episode`)."""

from mrcap_env.metrics.spec import METRICS, MetricSpec, markdown_reference, metric

__all__ = ["METRICS", "MetricSpec", "markdown_reference", "metric"]
