"""The paper's evaluation protocol (splits, cost grids, regret, deferral curves and AIQ, statistics, the scanner
option, the per-seed protocol) and the appendix analyses built on it (experiments/)."""
