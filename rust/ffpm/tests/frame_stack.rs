//! Frame-stack ring buffer: oldest-first read-out and the Eq. 1 start-up padding.

use ffpm::{FfpmError, FrameStack};

fn read(stack: &FrameStack) -> Vec<u8> {
    let mut out = vec![0; stack.frames() * stack.item_len()];
    stack.stack_into(&mut out).expect("stack_into");
    out
}

#[test]
fn start_up_pads_with_the_oldest_frame() {
    let mut s = FrameStack::new(4, 2).expect("new");
    let mut out = [0u8; 8];
    assert!(
        matches!(s.stack_into(&mut out), Err(FfpmError::Shape { .. })),
        "an empty stack has nothing to pad with"
    );
    assert!(s.latest().is_none());

    s.push(&[1, 1]).expect("push");
    // One frame: every slot is i1, every difference image is zero.
    assert_eq!(read(&s), [1, 1, 1, 1, 1, 1, 1, 1]);
    s.push(&[2, 2]).expect("push");
    // Two frames: [i1, i1, i1, i2]; differences [0 (Eq. 1: |s1 - s0|), 0, 0, |i2 - i1|].
    assert_eq!(read(&s), [1, 1, 1, 1, 1, 1, 2, 2]);
    s.push(&[3, 3]).expect("push");
    assert_eq!(read(&s), [1, 1, 1, 1, 2, 2, 3, 3]);
    s.push(&[4, 4]).expect("push");
    assert_eq!(read(&s), [1, 1, 2, 2, 3, 3, 4, 4]);
    assert_eq!(s.len(), 4);
}

#[test]
fn ring_keeps_the_latest_t_frames_oldest_first() {
    let mut s = FrameStack::new(3, 1).expect("new");
    for v in 1..=10u8 {
        s.push(&[v]).expect("push");
        assert_eq!(s.latest(), Some(&[v][..]));
    }
    assert_eq!(read(&s), [8, 9, 10]);
    s.reset();
    assert!(s.is_empty());
    s.push(&[42]).expect("push");
    assert_eq!(read(&s), [42, 42, 42], "reset starts a new episode: no frames from before it");
}

#[test]
fn single_frame_stack_and_bad_input() {
    // T = 1 (Eq. 1's third case): the stack is just the newest frame.
    let mut s = FrameStack::new(1, 3).expect("new");
    s.push(&[1, 2, 3]).expect("push");
    s.push(&[4, 5, 6]).expect("push");
    assert_eq!(read(&s), [4, 5, 6]);

    assert!(matches!(s.push(&[1, 2]), Err(FfpmError::Shape { .. })));
    assert!(matches!(s.stack_into(&mut [0; 4]), Err(FfpmError::Shape { .. })));
    assert!(
        matches!(FrameStack::<u8>::new(0, 3), Err(FfpmError::Config { field, .. }) if field == "frames")
    );
    assert!(
        matches!(FrameStack::<f32>::new(2, 0), Err(FfpmError::Config { field, .. }) if field == "item_len")
    );
}
