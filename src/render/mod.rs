//! Previews and plots.
