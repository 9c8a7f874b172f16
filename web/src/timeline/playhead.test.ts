import { describe, expect, it, vi } from 'vitest';
import { Playhead } from './playhead';

describe('Playhead', () => {
  it('advances one frame per 1/fps seconds of play and loops at the end', () => {
    const p = new Playhead(40, 20);
    p.advance(0.5);
    expect(p.frame).toBe(0); // paused: time stands still
    p.play();
    p.advance(0.05);
    expect(p.frame).toBe(1);
    for (let i = 0; i < 9; i++) p.advance(0.05);
    expect(p.frame).toBe(10); // 0.5 s at 20 fps, despite float sums of 0.05
    p.advance(1.5); // 2.0 s = the whole take: back to the start
    expect(p.frame).toBe(0);
    p.advance(0.049);
    expect(p.frame).toBe(0);
  });

  it('seeks to exact frames, clamped to the take', () => {
    const p = new Playhead(120, 20);
    p.seek(37);
    expect(p.frame).toBe(37);
    p.seek(500);
    expect(p.frame).toBe(119);
    p.seek(-3);
    expect(p.frame).toBe(0);
    p.seek(37);
    p.play();
    p.advance(0.05);
    expect(p.frame).toBe(38); // playing on from a seek keeps frame accuracy
  });

  it('steps one frame, wrapping, and pauses', () => {
    const p = new Playhead(10, 20);
    p.play();
    p.step(-1);
    expect(p.frame).toBe(9);
    expect(p.playing).toBe(false);
    p.step(1);
    expect(p.frame).toBe(0);
  });

  it('notifies only on a change, with a new snapshot each time', () => {
    const p = new Playhead(10, 20);
    const listener = vi.fn();
    const unsubscribe = p.subscribe(listener);
    const before = p.getSnapshot();
    p.seek(0);
    p.pause();
    expect(listener).not.toHaveBeenCalled();
    expect(p.getSnapshot()).toBe(before);
    p.toggle();
    expect(listener).toHaveBeenCalledTimes(1);
    expect(p.getSnapshot()).toEqual({ frame: 0, nFrames: 10, fps: 20, playing: true, speed: 1, loop: true });
    unsubscribe();
    p.toggle();
    expect(listener).toHaveBeenCalledTimes(1);
  });

  it('does not play a take of fewer than two frames', () => {
    const p = new Playhead(1, 20);
    p.play();
    expect(p.playing).toBe(false);
    p.reset(0, 20);
    p.step(1);
    expect(p.frame).toBe(0);
  });

  it('plays at 0.25x to 2x, clamped', () => {
    const p = new Playhead(100, 20);
    p.play();
    p.setSpeed(2);
    p.advance(0.5);
    expect(p.frame).toBe(20);
    p.setSpeed(0.25);
    p.advance(0.4);
    expect(p.frame).toBe(22);
    p.setSpeed(10);
    expect(p.speed).toBe(2);
    p.setSpeed(0);
    expect(p.speed).toBe(0.25);
  });

  it('stops on the last frame when not looping, and plays again from the start', () => {
    const p = new Playhead(10, 20);
    p.setLoop(false);
    p.play();
    p.advance(0.7);
    expect(p.frame).toBe(9);
    expect(p.playing).toBe(false);
    p.play();
    expect(p.frame).toBe(0);
    expect(p.playing).toBe(true);
  });

  it('keeps its place while the clip grows or its tail is cut', () => {
    const p = new Playhead(40, 20);
    p.play();
    p.advance(1.5);
    expect(p.frame).toBe(30);
    p.extend(80);
    expect(p.frame).toBe(30);
    p.advance(1);
    expect(p.frame).toBe(50); // no loop at the old end
    p.extend(45);
    expect(p.frame).toBe(44);
    p.advance(0.05);
    expect(p.frame).toBe(0);
  });
});
