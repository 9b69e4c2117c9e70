//! The IPC layer of sead over iceoryx2 (DESIGN.md §4): the services under `sea/<instance>/`.
