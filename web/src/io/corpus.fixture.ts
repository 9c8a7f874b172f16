// Corpus files for the io tests: single members of the archives in ../shared/data (beside the
// repository, as the Python tests find it), streamed by tar, never unpacked.
import { execFileSync } from 'node:child_process';
import { existsSync } from 'node:fs';
import { fileURLToPath } from 'node:url';

const DATA = fileURLToPath(new URL('../../../../shared/data/', import.meta.url));

/** One member of a corpus archive, streamed by tar (the archives are never unpacked). */
const members = new Map<string, string>();
export function corpusMember(archive: string, member: string): string {
  const cached = members.get(member);
  if (cached !== undefined) return cached;
  const path = `${DATA}${archive}`;
  if (!existsSync(path))
    throw new Error(`corpus archive ${path} not present (../shared/data beside the repo)`);
  const text = execFileSync('tar', ['-xJOf', path, member], {
    encoding: 'utf8',
    maxBuffer: 64 * 1024 * 1024,
  });
  members.set(member, text);
  return text;
}

export const BANDAI_WALK = [
  'bandai-namco/dataset-1.tar.xz',
  'Bandai-Namco-Research-Motiondataset-1/data/dataset-1_walk_normal_001.bvh',
] as const;
export const CGSPEED_05_03 = ['cmu-dance/cgspeed-bvh.tar.xz', 'cgspeed-bvh/05_03.bvh'] as const;

// The same renaming as io_vectors.py's CGSPEED_TO_MIXAMO (Mixamo has Spine, Spine1, Spine2, one Neck).
export const CGSPEED_TO_MIXAMO: Record<string, string> = {
  LHipJoint: 'LeftHipJoint',
  RHipJoint: 'RightHipJoint',
  LowerBack: 'Waist',
  Neck: 'Spine2',
  Neck1: 'Neck',
};
/** BVH text with ROOT/JOINT names renamed (others kept) and `prefix` put before each. */
export function renameJoints(text: string, names: Record<string, string>, prefix = ''): string {
  return text.replace(
    /^(\s*(?:ROOT|JOINT)\s+)(\S+)/gm,
    (_m, head: string, name: string) => `${head}${prefix}${names[name] ?? name}`,
  );
}
