//! After the spectral stage: bone lengths, filters, positions to rotations.
