//! Figures of runs, trials and controller comparisons (plotters, PNG and SVG).
