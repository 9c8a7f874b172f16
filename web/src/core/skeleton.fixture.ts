// A valid skeleton file built from the constants, for tests that must not depend on testdata/.
import { JOINT_NAMES } from './skeleton';

export const SMPL_PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19];

export function skeletonFile(): Record<string, unknown> {
  return {
    names: [...JOINT_NAMES],
    parents: [...SMPL_PARENTS],
    offsets: JOINT_NAMES.map((_, j) => (j === 0 ? [0, 0, 0] : [0, 0.1, 0])),
    fps: 20,
    n_features: 263,
    feature_slices: {
      root_rot_vel: [0, 1],
      root_lin_vel: [1, 3],
      root_y: [3, 4],
      ric: [4, 67],
      rot6d: [67, 193],
      local_vel: [193, 259],
      foot_contact: [259, 263],
    },
    foot_joints: [7, 10, 8, 11],
    face_joints: [1, 2, 16, 17],
  };
}
