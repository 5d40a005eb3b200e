//! Host platform crate (std): everything that touches files, the terminal or the heap.
