//! Spectral style transfer (DESIGN.md, "The spectral transfer").
