"""The four pipeline services. They never import each other: they meet in giveway.schemas."""
