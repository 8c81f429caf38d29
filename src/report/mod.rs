//! Batch output: CSV traces, metrics.json, learned MFs and SVG plots.
