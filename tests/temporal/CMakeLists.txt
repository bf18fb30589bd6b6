# conformance suite (enabled once the plugins land)
