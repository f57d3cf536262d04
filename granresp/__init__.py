"""granresp."""
