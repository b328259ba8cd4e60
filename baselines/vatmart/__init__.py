"""A VAT-Mart-style agent (Wu et al., ICLR 2022): trajectory proposals, their scorer and per-point actionability."""
