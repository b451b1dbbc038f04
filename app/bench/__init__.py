"""Benches: throughput against the physics limit, and the page in headless chromium."""
