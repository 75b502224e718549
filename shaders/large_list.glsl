// Appending to the large list that raster_large.comp is dispatched over (raster_fill.glsl says
// what an entry is). The including shader declares the `large_list` buffer.
void append_large(uint hyp_and_flag, uint tri, int units) {
  const uint slot = atomicAdd(large_list.count, 1u);
  if (slot < kEntriesPerRow) atomicAdd(large_list.dispatch_x, 1u);
  if (slot % kEntriesPerRow == 0u) atomicAdd(large_list.dispatch_z, 1u);
  atomicMax(large_list.dispatch_y, uint(units + 63) / 64u);
  large_list.entries[slot] = uvec2(hyp_and_flag, tri);
}
