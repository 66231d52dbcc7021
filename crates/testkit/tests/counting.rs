//! The counting allocator sees the calling thread's allocations, and only those.

#[global_allocator]
static GLOBAL: kfc_testkit::CountingAllocator = kfc_testkit::CountingAllocator;

#[test]
fn it_counts_this_threads_allocations_and_not_another_threads() {
    let before = kfc_testkit::allocations();
    let v: Vec<u64> = Vec::with_capacity(16);
    let mut w = v;
    w.reserve(1000);
    assert_eq!(kfc_testkit::allocations() - before, 2, "one allocation, one reallocation");
    let before = kfc_testkit::allocations();
    std::thread::scope(|s| {
        s.spawn(|| drop(std::hint::black_box(vec![0u8; 64])));
    });
    // Spawning may allocate on this thread (the thread's handle); the other thread's vector not.
    let spawned = kfc_testkit::allocations() - before;
    let before = kfc_testkit::allocations();
    std::thread::scope(|s| {
        s.spawn(|| drop(std::hint::black_box(vec![vec![0u8; 64]; 100])));
    });
    assert_eq!(kfc_testkit::allocations() - before, spawned, "the other thread's 101 allocations did not count");
}
