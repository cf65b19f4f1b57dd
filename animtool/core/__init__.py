"""Math and the data model: quaternions, transforms, skeletons, clips, assets. No file formats."""
