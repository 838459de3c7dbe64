"""The RT/non-RT bridge: fixed-size records and the rings that carry them."""
