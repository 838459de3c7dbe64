"""The companion (non-RT) side: links, logging, parameter storage, command handling."""
