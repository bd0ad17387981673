"""Online quality assessment by bounded recoverability (the paper's appendix on online ego data quality)."""
