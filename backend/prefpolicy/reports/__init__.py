"""plotly figures (:mod:`.charts`) and the files ``prefpolicy reproduce`` writes
(:mod:`.reproduction`)."""
